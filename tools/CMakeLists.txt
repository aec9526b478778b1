# tools: the binpick command line and the controller simulator (controller_sim/). The CLI uses
# calib, service and everything below; nothing uses tools.
add_subdirectory(controller_sim)

add_executable(binpick
  main.cpp cmd_locate.cpp cmd_pose.cpp cmd_synth.cpp cmd_demo.cpp cmd_config.cpp
  cmd_calibrate.cpp cmd_teach.cpp cmd_run.cpp cmd_part.cpp)
target_link_libraries(binpick PRIVATE binpick_calib binpick_service CLI11::CLI11)
binpick_warnings(binpick)
if(BINPICK_PCH)
  # CLI11 is header-only and slow to parse, so it is precompiled too; the subcommands get their
  # own header.
  target_precompile_headers(binpick PRIVATE ${BINPICK_PCH_HEADERS} <CLI/CLI.hpp> <spdlog/spdlog.h>)
endif()
add_dependencies(binpick binpick-controller-sim)
