# Operators of the add-on (each: validate, call the logic, report); found by F3 search.
from . import body, dress, files, footage, solve

classes = footage.classes + body.classes + solve.classes + dress.classes + files.classes
