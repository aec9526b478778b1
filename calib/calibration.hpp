#pragma once
/// \file calibration.hpp
/// Eye-to-Hand hand-eye calibration, all of it: a fixed camera, a calibration board held by
/// the robot's flange, and the two constant unknowns T_rob_cam (camera into robot base) and
/// T_flange_board. An umbrella over the headers of the calib layer's calibration parts (include
/// those directly where only one part is needed):
///  - calib/board.hpp: the board (config, corner model, detection, texture);
///  - calib/dataset.hpp: camera models, captures and datasets of robot poses with captures;
///  - calib/hand_eye.hpp: observations and the solver (OpenCV methods, refinement, rotation
///    diversity, comparison of the methods);
///  - calib/hand_eye_report.hpp: the result as YAML, the summary, the Markdown comparison and
///    the pictures;
///  - calib/synthetic_dataset.hpp: synthetic observations and datasets with known truth;
///  - core/pose_file.hpp: the robot pose files (and hand-eye results) read and written.
///
/// Units: mm and radians inside; degrees only where a person reads or types them.

#include "calib/board.hpp"
#include "calib/dataset.hpp"
#include "calib/hand_eye.hpp"
#include "calib/hand_eye_report.hpp"
#include "calib/synthetic_dataset.hpp"
#include "core/pose_file.hpp"
