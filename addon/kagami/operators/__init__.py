# Operators of the add-on (each: validate, call the logic, report); found by F3 search.
from . import autopose, body, dress, files, footage, solve

classes = footage.classes + body.classes + autopose.classes + solve.classes + dress.classes + files.classes
