cmake_minimum_required(VERSION 3.18)
# The version has one home, the public header's macros (what a program compiles against).
file(STRINGS "${CMAKE_CURRENT_SOURCE_DIR}/include/sirvdb.h" _sirvdb_version REGEX "^#define SIRVDB_VERSION_(MAJOR|MINOR|PATCH) ")
foreach(_part MAJOR MINOR PATCH)
  string(REGEX REPLACE ".*#define SIRVDB_VERSION_${_part} ([0-9]+).*" "\\1" _sirvdb_${_part} "${_sirvdb_version}")
endforeach()
project(sirvdb VERSION ${_sirvdb_MAJOR}.${_sirvdb_MINOR}.${_sirvdb_PATCH} LANGUAGES C CXX)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_C_FLAGS_RELEASE "-O2 -g")
set(CMAKE_CXX_FLAGS_RELEASE "-O2 -g")

add_compile_options(-Wall -Wextra -Werror)
# Every object may end up in the shared libsirvdb.so (a plugin or a Python module links it).
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Instrumented builds (CI): SIRVDB_SANITIZE runs everything under ASan + UBSan;
# SIRVDB_FUZZ (clang) also instruments the libraries for libFuzzer's coverage and builds
# tests/fuzz. Sanitized objects stay out of the shared library (their runtime is the
# executable's).
option(SIRVDB_SANITIZE "build with -fsanitize=address,undefined" OFF)
option(SIRVDB_FUZZ "build the libFuzzer targets, the libraries instrumented (clang)" OFF)
if(SIRVDB_FUZZ)
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
  # The reference kernels' inner loops compare indices and floats only: tracing those
  # compares guides nothing and took 79% of fuzz_roundtrip's time (perf), so they keep
  # edge coverage and ASan but drop libFuzzer's compare tracing.
  set_source_files_properties(src/nn/nn_ref.c src/nn/nn_ref_bwd.c PROPERTIES COMPILE_OPTIONS -fno-sanitize-coverage=trace-cmp)
elseif(SIRVDB_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
set(SIRVDB_INSTRUMENTED $<OR:$<BOOL:${SIRVDB_FUZZ}>,$<BOOL:${SIRVDB_SANITIZE}>>)
add_compile_definitions(_POSIX_C_SOURCE=200809L SIRVDB_VERSION="${PROJECT_VERSION}")

find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(OPENMESH REQUIRED IMPORTED_TARGET openmesh)
pkg_check_modules(TBB REQUIRED IMPORTED_TARGET tbb)
pkg_check_modules(IMATH REQUIRED IMPORTED_TARGET Imath)
pkg_check_modules(BLOSC REQUIRED IMPORTED_TARGET blosc)
find_library(OPENVDB_LIB openvdb REQUIRED)
find_path(OPENVDB_INCLUDE openvdb/openvdb.h REQUIRED)

# The shipped models (models/*.snc) are compiled in the same way as the kernels below;
# SIRVDB_DEFAULT_MODEL names the one `--model default` means.
set(SIRVDB_DEFAULT_MODEL "vr2" CACHE STRING "the shipped model used by default")
# A removed file changes no file's time, so the list itself is a dependency: the glob
# re-runs CMake when the set changes, and file(CONFIGURE) rewrites the list only then.
file(GLOB SIRVDB_MODEL_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/models/*.snc)
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/models.list CONTENT "${SIRVDB_MODEL_FILES}")
set(SIRVDB_MODELS_EMBEDDED ${CMAKE_BINARY_DIR}/generated/models_embedded.c)
add_custom_command(OUTPUT ${SIRVDB_MODELS_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DDIR=${CMAKE_SOURCE_DIR}/models -DEXT=snc -DSYMBOL=sv_models_embedded
          -DOUT=${SIRVDB_MODELS_EMBEDDED} -P ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  DEPENDS ${SIRVDB_MODEL_FILES} ${CMAKE_BINARY_DIR}/generated/models.list ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  COMMENT "Embedding the shipped models from models/"
  VERBATIM)

# libsirvdb: the C11 core, the OpenMesh shim and the OpenVDB shim.
add_library(sirvdb_core STATIC
  ${SIRVDB_MODELS_EMBEDDED}
  src/base/error.c
  src/base/path_util.c
  src/base/c_locale.c
  src/base/clock.c
  src/base/huge_alloc.c
  src/base/parallel.c
  src/base/checksum.c
  src/base/sealed.c
  src/mesh/mesh.c
  src/mesh/mesh_io.cpp
  src/mesh/mesh_sniff.c
  src/mesh/text_read.c
  src/mesh/ply_read.c
  src/mesh/mesh_write.c
  src/mesh/mesh_topology.c
  src/sir/bvh.c
  src/sir/sdf.c
  src/sir/sir.c
  src/sir/surface.c
  src/sir/vdb_isolate.c
  src/sir/smc.c
  src/metrics/sample.c
  src/metrics/kdtree.c
  src/metrics/metrics.c
  src/model/snc_arch.c
  src/model/snc_model.c
  src/model/entropy_model.c
  src/model/models.c
  src/nn/sparse.c
  src/nn/nn_ref.c
  src/nn/nn_ref_bwd.c
  src/nn/nn_grad_maps.c
  src/nn/nn_backend_ref.c
  src/nn/snc_graph.c
  src/nn/snc_net.c
  src/nn/snc_tiles.c
  src/codec/latent_coder.c
  src/codec/sirz.c
  src/codec/sirs.c
  src/codec/decoder_update.c
  src/codec/rangecoder.c
  src/codec/octree_coder.c
  src/codec/codec.c
  src/train/train_data.c
  src/train/snc_train.c
  src/train/refine.c
  src/train/fit.c
  vdb/sirvdb_vdb.cpp
)
# src/ by layer (HACKING.md); the headers are included by name
set(SIRVDB_SRC_DIRS src/base src/mesh src/sir src/metrics src/model src/codec src/nn src/train)
target_include_directories(sirvdb_core PUBLIC ${SIRVDB_SRC_DIRS} vdb)
set_source_files_properties(src/model/models.c PROPERTIES COMPILE_DEFINITIONS "SIRVDB_DEFAULT_MODEL=\"${SIRVDB_DEFAULT_MODEL}\"")
target_include_directories(sirvdb_core SYSTEM PRIVATE ${OPENVDB_INCLUDE})
# OpenMesh templates trip -Wextra (inside its headers and the std ones they instantiate).
set_source_files_properties(src/mesh/mesh_io.cpp PROPERTIES COMPILE_OPTIONS "-Wno-deprecated-copy;-Wno-unused-parameter;$<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>")
target_link_libraries(sirvdb_core PRIVATE PkgConfig::OPENMESH ${OPENVDB_LIB} PkgConfig::TBB
  PkgConfig::IMATH PkgConfig::BLOSC PUBLIC Threads::Threads m)

add_executable(sirvdb
  src/cli/main.c
  src/cli/cmd_sir.c
  src/cli/cmd_eval.c
  src/cli/cmd_model.c
  src/cli/cmd_devices.c
  src/cli/cmd_codec.c
  src/cli/cmd_sequence.c
  src/cli/cmd_train.c
  src/cli/train_mpi.c
)
target_link_libraries(sirvdb PRIVATE sirvdb_core sirvdb_cl)
# Data-parallel training under mpirun when Debian's OpenMPI (libopenmpi-dev) is there;
# without it `sirvdb train` is one process, as before (src/cli/train_mpi.h).
option(SIRVDB_WITH_MPI "build `sirvdb train` with MPI when it is found" ON)
if(SIRVDB_WITH_MPI)
  find_package(MPI COMPONENTS C QUIET)
endif()
if(MPI_C_FOUND)
  target_compile_definitions(sirvdb PRIVATE SIRVDB_MPI)
  target_link_libraries(sirvdb PRIVATE MPI::MPI_C)
  message(STATUS "sirvdb train: MPI ${MPI_C_VERSION} (data-parallel training under mpirun)")
else()
  message(STATUS "sirvdb train: no MPI (libopenmpi-dev): one process")
endif()

# sirvdb_cl: the OpenCL backend (device layer, kernels, their launches and the backend
# interface over them), opening a backend by name, and the public API on top. The kernels in cl/*.cl are embedded as C strings by cmake/embed.cmake
# (CMake only, no xxd) into a generated cl_sources.c: nothing is read at run time.
find_package(OpenCL REQUIRED)
file(GLOB SIRVDB_CL_KERNELS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/cl/*.cl)
file(CONFIGURE OUTPUT ${CMAKE_BINARY_DIR}/generated/cl.list CONTENT "${SIRVDB_CL_KERNELS}")
set(SIRVDB_CL_EMBEDDED ${CMAKE_BINARY_DIR}/generated/cl_sources.c)
add_custom_command(OUTPUT ${SIRVDB_CL_EMBEDDED}
  COMMAND ${CMAKE_COMMAND} -DDIR=${CMAKE_SOURCE_DIR}/cl -DEXT=cl -DSYMBOL=sv_cl_embedded_sources
          -DOUT=${SIRVDB_CL_EMBEDDED} -P ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  DEPENDS ${SIRVDB_CL_KERNELS} ${CMAKE_BINARY_DIR}/generated/cl.list ${CMAKE_SOURCE_DIR}/cmake/embed.cmake
  COMMENT "Embedding OpenCL kernels from cl/"
  VERBATIM)
add_library(sirvdb_cl STATIC
  src/opencl/cl_device.c
  src/opencl/cl_cache.c
  src/opencl/nn_cl.c
  src/opencl/nn_cl_bwd.c
  src/opencl/nn_backend_cl.c
  src/opencl/backend.c
  src/api/api.c
  ${SIRVDB_CL_EMBEDDED}
)
target_include_directories(sirvdb_cl PUBLIC src/opencl include)
target_compile_definitions(sirvdb_cl PUBLIC CL_TARGET_OPENCL_VERSION=120)
target_link_libraries(sirvdb_cl PUBLIC OpenCL::OpenCL sirvdb_core m)

# The public libraries: libsirvdb.so and libsirvdb.a, the objects of both internal
# libraries behind include/sirvdb.h. The shared one exports the sirvdb_* functions only.
set(SIRVDB_PUBLIC_OBJECTS $<TARGET_OBJECTS:sirvdb_core> $<TARGET_OBJECTS:sirvdb_cl>)
set(SIRVDB_PRIVATE_LIBS PkgConfig::OPENMESH ${OPENVDB_LIB} PkgConfig::TBB PkgConfig::IMATH PkgConfig::BLOSC
  OpenCL::OpenCL Threads::Threads m)
add_library(sirvdb_shared SHARED ${SIRVDB_PUBLIC_OBJECTS})
if(SIRVDB_FUZZ OR SIRVDB_SANITIZE)
  set_target_properties(sirvdb_shared PROPERTIES EXCLUDE_FROM_ALL ON)
endif()
set_target_properties(sirvdb_shared PROPERTIES OUTPUT_NAME sirvdb VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR} LINKER_LANGUAGE CXX)
target_link_libraries(sirvdb_shared PRIVATE ${SIRVDB_PRIVATE_LIBS})
target_link_options(sirvdb_shared PRIVATE -Wl,--version-script=${CMAKE_SOURCE_DIR}/cmake/sirvdb.map
  $<$<NOT:${SIRVDB_INSTRUMENTED}>:-Wl,--no-undefined>)
set_property(TARGET sirvdb_shared APPEND PROPERTY LINK_DEPENDS ${CMAKE_SOURCE_DIR}/cmake/sirvdb.map)
target_include_directories(sirvdb_shared INTERFACE ${CMAKE_SOURCE_DIR}/include)
add_library(sirvdb_static STATIC ${SIRVDB_PUBLIC_OBJECTS})
set_target_properties(sirvdb_static PROPERTIES OUTPUT_NAME sirvdb)

include(GNUInstallDirs)
install(TARGETS sirvdb RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS sirvdb_shared sirvdb_static LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(FILES include/sirvdb.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES ${SIRVDB_MODEL_FILES} DESTINATION ${CMAKE_INSTALL_DATADIR}/sirvdb/models)
# what a static link needs besides libsirvdb.a, for sirvdb.pc and sirvdbConfig.cmake
set(SIRVDB_PC_REQUIRES_PRIVATE "openmesh tbb Imath blosc OpenCL")
set(SIRVDB_PC_LIBS_PRIVATE "-lopenvdb -lstdc++ -lpthread -lm")
configure_file(cmake/sirvdb.pc.in ${CMAKE_BINARY_DIR}/sirvdb.pc @ONLY)
configure_file(cmake/sirvdbConfig.cmake.in ${CMAKE_BINARY_DIR}/sirvdbConfig.cmake @ONLY)
include(CMakePackageConfigHelpers)
# A program written for 0.6 builds and runs against any later 0.x: the options and stats
# structs carry their size (include/sirvdb.h), fields are only ever added, and the soname
# is the major version. So a request for 0.6 is met by 0.8 (SameMinorVersion refused it).
write_basic_package_version_file(${CMAKE_BINARY_DIR}/sirvdbConfigVersion.cmake COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_BINARY_DIR}/sirvdb.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
install(FILES ${CMAKE_BINARY_DIR}/sirvdbConfig.cmake ${CMAKE_BINARY_DIR}/sirvdbConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/sirvdb)

enable_testing()
add_subdirectory(tests)
add_subdirectory(benchmarks)
