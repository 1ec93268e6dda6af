# Unit and end-to-end tests. Each test program exits non-zero on any failed check.
set(SIRVDB_MESHES "${CMAKE_SOURCE_DIR}/../shared/meshes" CACHE PATH "the shared mesh corpus")

add_library(sirvdb_test_shapes STATIC shapes.c)
target_link_libraries(sirvdb_test_shapes PUBLIC sirvdb_core)

function(sirvdb_test name)
  add_executable(${name} ${name}.c)
  target_link_libraries(${name} PRIVATE sirvdb_test_shapes sirvdb_core)
  add_test(NAME ${name} COMMAND ${name} ${ARGN})
endfunction()

sirvdb_test(test_sdf ${SIRVDB_MESHES})
sirvdb_test(test_smc)
sirvdb_test(test_vdb)
# Blender (headless) imports a decoded level set and meshes it (Volume to Mesh), when it is
# installed (scripts/install-deps.sh --interop, as CI runs it).
find_program(SIRVDB_BLENDER blender)
if(SIRVDB_BLENDER)
  add_test(NAME blender_interop COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/blender_interop.sh $<TARGET_FILE:sirvdb>
           ${CMAKE_SOURCE_DIR}/examples/homer.ply ${SIRVDB_BLENDER})
  set_tests_properties(blender_interop PROPERTIES TIMEOUT 300)
else()
  message(STATUS "blender not found: the Blender interop test is skipped (scripts/install-deps.sh --interop)")
endif()
add_test(NAME cli_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.sh $<TARGET_FILE:sirvdb> ${CMAKE_SOURCE_DIR}/examples/homer.ply)
if(SIRVDB_SANITIZE OR SIRVDB_FUZZ)
  set_tests_properties(cli_test PROPERTIES ENVIRONMENT SIRVDB_SANITIZED=1)
endif()
# Frame sequences (.sirs) on test sequences made by seqgen (also benchmarks/sequences.sh's).
add_executable(seqgen seqgen.c)
target_link_libraries(seqgen PRIVATE sirvdb_core m)
add_test(NAME sequence_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sequence_test.sh $<TARGET_FILE:sirvdb>
  $<TARGET_FILE:seqgen> ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(sequence_test PROPERTIES TIMEOUT 300)
# the committed training state resumes exactly (models/state/)
add_test(NAME state_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/state_test.sh $<TARGET_FILE:sirvdb>
  ${CMAKE_SOURCE_DIR}/models/state ${SIRVDB_MESHES})
set_tests_properties(state_test PROPERTIES TIMEOUT 300)
# data-parallel training under mpirun equals one process with the same batch (train_mpi.h)
if(MPI_C_FOUND AND MPIEXEC_EXECUTABLE)
  add_test(NAME mpi_train_test COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/mpi_train_test.sh $<TARGET_FILE:sirvdb>
    ${MPIEXEC_EXECUTABLE} ${CMAKE_SOURCE_DIR}/examples/homer.ply)
  set_tests_properties(mpi_train_test PROPERTIES TIMEOUT 300)
  if(SIRVDB_SANITIZE OR SIRVDB_FUZZ)
    set_tests_properties(mpi_train_test PROPERTIES ENVIRONMENT SIRVDB_SANITIZED=1)
  endif()
else()
  message(STATUS "MPI not found: the data-parallel training test is skipped (libopenmpi-dev)")
endif()
sirvdb_test(test_metrics)
sirvdb_test(test_model)
sirvdb_test(test_roundtrip ${SIRVDB_MESHES})
sirvdb_test(test_mesh_corrupt ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_mesh_corrupt PROPERTIES TIMEOUT 120)
# the mesh readers and writers under a comma-decimal locale a host program may set: a
# de_DE.UTF-8 made here by localedef (Debian's locales package), found through LOCPATH
file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/locale) # localedef makes no parent folder
add_test(NAME locale_setup COMMAND localedef -i de_DE -f UTF-8 ${CMAKE_CURRENT_BINARY_DIR}/locale/de_DE.UTF-8)
set_tests_properties(locale_setup PROPERTIES FIXTURES_SETUP comma_locale)
sirvdb_test(test_locale ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_locale PROPERTIES FIXTURES_REQUIRED comma_locale
  ENVIRONMENT LOCPATH=${CMAKE_CURRENT_BINARY_DIR}/locale)

# the public API through the shared library, as a program outside the tree links it
# (instrumented builds: the same objects statically)
add_executable(test_api test_api.c)
if(SIRVDB_FUZZ OR SIRVDB_SANITIZE)
  target_link_libraries(test_api PRIVATE sirvdb_cl)
  target_include_directories(test_api PRIVATE ${CMAKE_SOURCE_DIR}/include)
else()
  target_link_libraries(test_api PRIVATE sirvdb_shared)
endif()
target_include_directories(test_api PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
add_test(NAME test_api COMMAND test_api ${CMAKE_SOURCE_DIR}/examples/homer.ply ${CMAKE_CURRENT_BINARY_DIR})

if(SIRVDB_FUZZ)
  add_subdirectory(fuzz)
endif()

# The kernels compile warning-free as OpenCL C 1.2 (the library builds them with -w, see
# src/opencl/cl_device.c, so warnings would otherwise go unseen), each after cl/gather16.cl
# as the programs are built, for both accumulator widths (SV_NATIVE_FLOAT).
find_program(SIRVDB_CLANG clang)
if(SIRVDB_CLANG)
  file(GLOB SIRVDB_CL_SOURCES ${CMAKE_SOURCE_DIR}/cl/*.cl)
  set(SIRVDB_CL_PRELUDE ${CMAKE_SOURCE_DIR}/cl/gather16.cl)
  add_test(NAME cl_warnings COMMAND ${CMAKE_COMMAND} -E env sh -c
           "for f in \"$@\"; do for w in 8 16; do p=${SIRVDB_CL_PRELUDE}; [ \"$f\" = \"$p\" ] && p=/dev/null; cat \"$p\" \"$f\" | ${SIRVDB_CLANG} -x cl -cl-std=CL1.2 -Xclang -finclude-default-header -fsyntax-only -Wall -Wextra -Werror -DSV_NATIVE_FLOAT=$w - || { echo \"cl_warnings: $f (SV_NATIVE_FLOAT=$w)\"; exit 1; }; done; done" sh ${SIRVDB_CL_SOURCES})
endif()

# The OpenCL kernels against their C references, one file per part (`checkkernels --test
# layers,topk,errors` for some, `--bench` for GFLOP/s).
add_executable(checkkernels checkkernels/main.c checkkernels/harness.c checkkernels/layers.c checkkernels/topk.c
  checkkernels/bench.c)
target_include_directories(checkkernels PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/checkkernels)
target_link_libraries(checkkernels PRIVATE sirvdb_cl)
add_test(NAME checkkernels COMMAND checkkernels)
# POCL_KERNEL_CACHE=0: PoCL compiles afresh each run and writes no kernel cache to disk.
set_tests_properties(checkkernels PROPERTIES TIMEOUT 120 ENVIRONMENT POCL_KERNEL_CACHE=0)

# The SNC forward pass (src/nn/snc_net.c) on both backends, reference against OpenCL. The plain C
# decode at K=128 takes ~80 s under ASan (the surface completion reruns the finest stage).
add_executable(test_clcache test_clcache.c)
target_link_libraries(test_clcache PRIVATE sirvdb_cl)
add_test(NAME test_clcache COMMAND test_clcache)
set_tests_properties(test_clcache PROPERTIES TIMEOUT 300)
add_executable(test_net test_net.c)
target_link_libraries(test_net PRIVATE sirvdb_cl)
add_test(NAME test_net COMMAND test_net ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_net PROPERTIES TIMEOUT 300 ENVIRONMENT POCL_KERNEL_CACHE=0)

# Kernel maps (src/nn/sparse.c) on both paths against brute force.
add_executable(test_sparse test_sparse.c)
target_link_libraries(test_sparse PRIVATE sirvdb_core)
add_test(NAME test_sparse COMMAND test_sparse)

# The range coder and the latent-coordinate octree coder (round trips, hostile streams).
sirvdb_test(test_rangecoder)
sirvdb_test(test_octree ${CMAKE_SOURCE_DIR}/examples/homer.ply)
sirvdb_test(test_latent)
sirvdb_test(test_sirs)
sirvdb_test(test_update)

# The codec end to end: bit-exact latents, both decoders, hostile files.
add_executable(test_codec test_codec.c)
target_link_libraries(test_codec PRIVATE sirvdb_test_shapes sirvdb_cl)
add_test(NAME test_codec COMMAND test_codec ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_codec PROPERTIES TIMEOUT 120 ENVIRONMENT POCL_KERNEL_CACHE=0)

# Encoder effort with latent refinement: lower loss and error, same bytes twice, the file
# decodes to what the encoder measured.
add_executable(test_refine test_refine.c)
target_link_libraries(test_refine PRIVATE sirvdb_test_shapes sirvdb_cl)
add_test(NAME test_refine COMMAND test_refine ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_refine PROPERTIES TIMEOUT 600 ENVIRONMENT POCL_KERNEL_CACHE=0)

# The tiled decoder (format version 6): exact with a whole-grid halo, close with the
# default one, hostile tile streams refused.
add_executable(test_tiles test_tiles.c)
target_link_libraries(test_tiles PRIVATE sirvdb_test_shapes sirvdb_cl)
add_test(NAME test_tiles COMMAND test_tiles ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_tiles PROPERTIES TIMEOUT 600)

# Decoder fitting for sequences (--fit-decoder): the fitted decoder is closer on its frame,
# deterministic, and not sent when it cannot pay.
add_executable(test_fit test_fit.c)
target_link_libraries(test_fit PRIVATE sirvdb_test_shapes sirvdb_cl)
add_test(NAME test_fit COMMAND test_fit ${CMAKE_SOURCE_DIR}/examples/homer.ply)
set_tests_properties(test_fit PROPERTIES TIMEOUT 600 ENVIRONMENT POCL_KERNEL_CACHE=0)

# The backward references against double-precision central differences (no device needed:
# the sparse maps and the references are in sirvdb_core).
add_library(sirvdb_test_twin STATIC twin.c)
target_link_libraries(sirvdb_test_twin PUBLIC sirvdb_core)
add_executable(test_grad test_grad.c)
target_link_libraries(test_grad PRIVATE sirvdb_test_twin)
add_test(NAME test_grad COMMAND test_grad)

# The training data: SIR cache, crops, the 48 cube symmetries, bad folders.
add_executable(test_train_data test_train_data.c)
target_link_libraries(test_train_data PRIVATE sirvdb_core sirvdb_test_shapes)
add_test(NAME test_train_data COMMAND test_train_data ${CMAKE_SOURCE_DIR}/examples/homer.ply)

# The SNC trainer (src/train/snc_train.c): whole-loss gradient check, overfitting, determinism,
# export and checkpoints.
add_executable(test_train test_train.c)
target_link_libraries(test_train PRIVATE sirvdb_test_twin sirvdb_cl)
add_test(NAME test_train COMMAND test_train)
set_tests_properties(test_train PROPERTIES TIMEOUT 120 ENVIRONMENT POCL_KERNEL_CACHE=0)

# The whole network's gradient (trainer on the device) against central differences of a
# double-precision twin of the whole loss.
add_executable(test_grad_net test_grad_net.c)
target_link_libraries(test_grad_net PRIVATE sirvdb_test_twin sirvdb_cl)
add_test(NAME test_grad_net COMMAND test_grad_net)
set_tests_properties(test_grad_net PROPERTIES TIMEOUT 120 ENVIRONMENT POCL_KERNEL_CACHE=0)

# BD-rate on synthetic curves: half the rate -> -50%, identical -> 0%, no overlap -> n/c.
add_test(NAME test_bdrate COMMAND $<TARGET_FILE:bdrate> --self-test)

# PoCL builds each program in a folder named by the program's hash under POCL_CACHE_DIR and,
# with POCL_KERNEL_CACHE=0, deletes that folder when the program is released: two tests
# building the same kernels at once (ctest -j2) then delete each other's files and PoCL
# aborts ("Final linking of kernel ... failed"). Every test gets its own folder.
get_property(sv_tests DIRECTORY PROPERTY TESTS)
foreach(t IN LISTS sv_tests)
  set_property(TEST ${t} APPEND PROPERTY ENVIRONMENT POCL_CACHE_DIR=${CMAKE_CURRENT_BINARY_DIR}/pocl-cache/${t})
endforeach()
