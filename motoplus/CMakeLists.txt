# motoplus: the controller application (C89, src/) and the POSIX host shim that runs it off the
# controller (host/), with the libFuzzer target of its line parser. Shares only the protocol text
# (robot_link/PROTOCOL.md) with the PC side.
find_package(Threads REQUIRED)

set(BINPICK_MP_APP_SOURCES
  src/bp_config.c src/bp_debug.c src/bp_hmac.c src/bp_parser.c src/bp_pose.c src/bp_io.c src/bp_session.c
  src/bp_server.c src/mpMain.c)

# The application sources must build with the MotoPlus SDK's old compiler: prove C89 here.
set_source_files_properties(${BINPICK_MP_APP_SOURCES} PROPERTIES
  COMPILE_OPTIONS "-std=c89;-pedantic-errors;-Wdeclaration-after-statement;-Werror=declaration-after-statement"
  COMPILE_DEFINITIONS "_DEFAULT_SOURCE;BP_HOST")
set_source_files_properties(host/mp_host.c PROPERTIES COMPILE_OPTIONS "-std=gnu99")

add_library(binpick_motoplus_host STATIC ${BINPICK_MP_APP_SOURCES} host/mp_host.c)
target_include_directories(binpick_motoplus_host PUBLIC
  ${CMAKE_CURRENT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR}/host/include)
target_link_libraries(binpick_motoplus_host PUBLIC Threads::Threads m)
target_compile_options(binpick_motoplus_host PRIVATE -Wall -Wextra)

if(BINPICK_FUZZ)
  if(CMAKE_C_COMPILER_ID MATCHES "Clang")
    add_executable(fuzz_line_parser fuzz/fuzz_line_parser.c src/bp_parser.c)
    target_include_directories(fuzz_line_parser PRIVATE src host/include)
    target_compile_options(fuzz_line_parser PRIVATE ${BINPICK_FUZZ_FLAGS})
    target_link_options(fuzz_line_parser PRIVATE ${BINPICK_FUZZ_FLAGS})
    target_link_libraries(fuzz_line_parser PRIVATE Threads::Threads m)
  else()
    message(WARNING "BINPICK_FUZZ needs clang (CMAKE_C_COMPILER=clang); fuzzers not built")
  endif()
endif()
