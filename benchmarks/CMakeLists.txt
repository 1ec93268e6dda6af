# Benchmarks: not tests. Each prints ratios against a peer measured in the same run.
add_executable(bench_eval bench_eval.c)
target_link_libraries(bench_eval PRIVATE sirvdb_core)
# The SNC network's encode/decode wall time per backend, with a per-op profile.
add_executable(bench_net bench_net.c)
target_link_libraries(bench_net PRIVATE sirvdb_cl)
