# cell: the oneTBB flow graph, the supervisor, capture and the cameras, pick choice, the
# simulated robot, the cell's metrics. Uses stages, sim, robot_link.
option(BINPICK_WITH_ZIVID "Build the Zivid camera adapter when the Zivid SDK is found" ON)
if(BINPICK_WITH_ZIVID)
  find_package(Zivid QUIET COMPONENTS Core)
endif()
binpick_layer(cell SOURCES camera.cpp sim_robot.cpp metrics.cpp cell.cpp graph.cpp capture.cpp
  supervisor.cpp status.cpp pick_frames.cpp
  PUBLIC binpick_stages binpick_sim binpick_robot_link TBB::tbb spdlog::spdlog)
target_compile_definitions(binpick_cell PRIVATE BINPICK_VERSION="${PROJECT_VERSION}")
if(Zivid_FOUND)
  message(STATUS "Zivid SDK found: building the Zivid camera adapter")
  target_sources(binpick_cell PRIVATE zivid_camera.cpp)
  target_compile_definitions(binpick_cell PUBLIC BINPICK_HAVE_ZIVID=1)
  target_link_libraries(binpick_cell PRIVATE Zivid::Core)
endif()
binpick_use_pch(binpick_cell)
