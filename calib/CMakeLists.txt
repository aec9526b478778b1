# calib: the calibration board, Eye-to-Hand hand-eye calibration (datasets, solver, report,
# synthetic sets) and teaching. Uses app.
binpick_layer(calib SOURCES board.cpp dataset.cpp hand_eye.cpp hand_eye_report.cpp
  synthetic_dataset.cpp teach.cpp PUBLIC binpick_app)
binpick_use_pch(binpick_calib)
