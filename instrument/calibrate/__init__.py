"""``rheo calibrate SCENE``: the calibration table of a DEM scene's two sectors.

plan.py decides what is measured (the scene's sectors at the asked angle, the flow-curve
specs, the tasks, whether a table already covers them) and builds the table; run.py runs the
tasks on dask.distributed; cli.py is the command. The tasks, their files and their
statistics are the flow-curve machinery's (instrument/flowcurve); docs/calibrate.md.
"""
