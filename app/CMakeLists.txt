# app: the cell config file and its validation, model loading, reports and pictures, the rig
# that assembles a cell from a config. Uses service, cell (and everything below them), OpenCV.
binpick_layer(app SOURCES app_config.cpp model_io.cpp picture.cpp report.cpp cell_rig.cpp
  part_profile_io.cpp model_cache.cpp
  PUBLIC binpick_cell binpick_service ${OpenCV_LIBS} spdlog::spdlog
  PRIVATE OpenSSL::Crypto)
target_compile_definitions(binpick_app PUBLIC
  BINPICK_DATA_DIR="${BINPICK_DATA_DIR}" BINPICK_CONFIG_DIR="${BINPICK_CONFIG_DIR}"
  BINPICK_VERSION="${PROJECT_VERSION}")
binpick_use_pch(binpick_app)
