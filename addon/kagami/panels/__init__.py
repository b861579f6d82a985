# Panels of the add-on: the "Kagami" tab of the 3D View sidebar.
from . import main

classes = main.classes
