# libFuzzer targets, one per parser of ours (clang only: cmake -DSIRVDB_FUZZ=ON with
# CC=clang). Run e.g. build/tests/fuzz/fuzz_ply -max_total_time=60 corpus_dir
foreach(t fuzz_ply fuzz_mesh_sniff fuzz_snc fuzz_octree)
  add_executable(${t} ${t}.c)
  target_compile_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${t} PRIVATE sirvdb_core)
endforeach()
# The .sirz parser needs the codec (sirvdb_cl).
add_executable(fuzz_sirz fuzz_sirz.c)
target_compile_options(fuzz_sirz PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_options(fuzz_sirz PRIVATE -fsanitize=fuzzer,address,undefined)
target_link_libraries(fuzz_sirz PRIVATE sirvdb_cl)
