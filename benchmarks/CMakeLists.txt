# Benchmarks: not tests. Each prints ratios against a peer measured in the same run.
add_executable(bench_eval bench_eval.c)
target_link_libraries(bench_eval PRIVATE sirvdb_core)
# The SNC network's encode/decode wall time per backend, with a per-op profile.
add_executable(bench_net bench_net.c)
target_link_libraries(bench_net PRIVATE sirvdb_cl)
# Latent coordinates: bits per point of the octree coder against order-0 octree and zlib.
find_package(ZLIB REQUIRED)
add_executable(bench_coords bench_coords.c)
target_link_libraries(bench_coords PRIVATE sirvdb_core ZLIB::ZLIB)
# BD-rate (Bjontegaard) and the tables of benchmarks/rd.sh (bdrate --self-test is a ctest).
add_executable(bdrate bdrate.c)
target_link_libraries(bdrate PRIVATE m)
# Would a sequence pay for its own entropy model (issue "Sequences")? Its latents' own histogram against the shipped tables.
add_executable(bench_latent_stats bench_latent_stats.c)
target_link_libraries(bench_latent_stats PRIVATE sirvdb_core m)
# What consecutive frames of a sequence share (issue "Sequences"): equal latents, and priming the coder with the frame before.
add_executable(bench_frames bench_frames.c)
target_link_libraries(bench_frames PRIVATE sirvdb_core m)
# The share of the true voxels the decoder keeps per level, for .sirz files of meshes (issue 12's goal: >= 99%).
add_executable(bench_kept bench_kept.c)
target_link_libraries(bench_kept PRIVATE sirvdb_cl)
