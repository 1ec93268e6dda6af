# libFuzzer targets, one per parser of ours and one round trip (clang only: cmake
# -DSIRVDB_FUZZ=ON with CC=clang; the top-level CMakeLists instruments the libraries
# too, so the fuzzer sees their coverage). Run e.g.
#   build-fuzz/tests/fuzz/fuzz_ply -max_total_time=60 tests/fuzz/corpus/fuzz_ply
# scripts/fuzz.sh runs them all on the committed seed corpora (CI: a short fixed time).
set(SIRVDB_FUZZ_FLAGS -fsanitize=fuzzer,address,undefined)
foreach(t fuzz_ply fuzz_mesh_sniff fuzz_snc fuzz_octree fuzz_mesh fuzz_vdb fuzz_sealed fuzz_sir_pack)
  add_executable(${t} ${t}.c)
  target_compile_options(${t} PRIVATE ${SIRVDB_FUZZ_FLAGS})
  target_link_options(${t} PRIVATE ${SIRVDB_FUZZ_FLAGS})
  target_link_libraries(${t} PRIVATE sirvdb_core)
endforeach()
# the isolated .vdb reader runs this build's sirvdb as its helper
target_compile_definitions(fuzz_vdb PRIVATE SIRVDB_HELPER="$<TARGET_FILE:sirvdb>")
add_dependencies(fuzz_vdb sirvdb)
# The .sirz parser and the round trip (on the C reference backend, no OpenCL).
foreach(t fuzz_sirz fuzz_sirs fuzz_roundtrip)
  add_executable(${t} ${t}.c)
  target_compile_options(${t} PRIVATE ${SIRVDB_FUZZ_FLAGS})
  target_link_options(${t} PRIVATE ${SIRVDB_FUZZ_FLAGS})
  target_link_libraries(${t} PRIVATE sirvdb_core)
endforeach()
