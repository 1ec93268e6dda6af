# Builds examples/api/example.c against an installed sirvdb:
#   cmake -S examples/api -B build-example -DCMAKE_PREFIX_PATH=PREFIX [-DSIRVDB_STATIC=ON]
cmake_minimum_required(VERSION 3.18)
project(sirvdb_example C CXX)
find_package(sirvdb 0.6 REQUIRED)
option(SIRVDB_STATIC "link libsirvdb.a instead of libsirvdb.so" OFF)
add_executable(example example.c)
target_link_libraries(example PRIVATE $<IF:$<BOOL:${SIRVDB_STATIC}>,sirvdb::sirvdb_static,sirvdb::sirvdb>)
