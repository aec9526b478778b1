add_executable(binpick_bench bench_localize.cpp)
target_link_libraries(binpick_bench PRIVATE binpick_app benchmark::benchmark)
target_compile_definitions(binpick_bench PRIVATE BINPICK_TEST_DATA_DIR="${BINPICK_DATA_DIR}")
binpick_warnings(binpick_bench)
