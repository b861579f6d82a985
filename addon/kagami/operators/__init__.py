# Operators of the add-on (each: validate, call the logic, report); found by F3 search.
from . import body, files, footage, solve

classes = footage.classes + body.classes + solve.classes + files.classes
