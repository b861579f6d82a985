# Panels and menus of the add-on: the "Kagami" tab of the 3D View sidebar, and menu entries that
# make the operators reachable from F3 search and File > Import / Export.
from . import main, menus

classes = main.classes + menus.classes
register_menus = menus.register_menus
unregister_menus = menus.unregister_menus
