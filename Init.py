# FreeCAD exec()s this file at start-up, with and without GUI (freecadcmd).
# FreeCAD has already put this folder on sys.path, so `import sizingwb` works
# from macros and scripts. Nothing is imported here, so start-up stays fast.
