# Benchmarks: not tests. Each prints ratios against a peer measured in the same run.
add_executable(bench_eval bench_eval.c)
target_link_libraries(bench_eval PRIVATE sirvdb_core)
