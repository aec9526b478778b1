# The controller simulator: the MotoPlus application on its POSIX host shim, an HSES server and
# the BINPICK job runner, as a library (for in-process tests) and the binpick-controller-sim
# program; and the libFuzzer target of its HSES decoder. Uses motoplus/ only.
add_library(binpick_controller_sim_core STATIC hses.c job_runner.cpp sim_controller.cpp)
set_source_files_properties(hses.c PROPERTIES COMPILE_OPTIONS "-std=gnu99")
target_include_directories(binpick_controller_sim_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(binpick_controller_sim_core PUBLIC binpick_motoplus_host)
target_compile_options(binpick_controller_sim_core PRIVATE -Wall -Wextra)

add_executable(binpick-controller-sim sim_main.cpp)
target_link_libraries(binpick-controller-sim PRIVATE binpick_controller_sim_core)
target_compile_options(binpick-controller-sim PRIVATE -Wall -Wextra)

if(BINPICK_FUZZ AND CMAKE_C_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_hses fuzz_hses.c hses.c ${PROJECT_SOURCE_DIR}/motoplus/host/mp_host.c)
  target_include_directories(fuzz_hses PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}
    ${PROJECT_SOURCE_DIR}/motoplus/host/include ${PROJECT_SOURCE_DIR}/motoplus/src)
  target_compile_options(fuzz_hses PRIVATE ${BINPICK_FUZZ_FLAGS})
  target_link_options(fuzz_hses PRIVATE ${BINPICK_FUZZ_FLAGS})
  target_link_libraries(fuzz_hses PRIVATE Threads::Threads m)
endif()
