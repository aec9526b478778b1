# core: poses and the one ZYX / position-variable conversion, the pick frames (eqs. 17-19), pose
# files, config reflection, memory figures. Uses Eigen and yaml-cpp only.
binpick_layer(core SOURCES pose.cpp pose_file.cpp memory.cpp file_write.cpp
  PUBLIC Eigen3::Eigen yaml-cpp nlohmann_json::nlohmann_json)
