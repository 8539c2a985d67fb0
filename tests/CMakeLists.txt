# Tests and benchmarks.
#  - tests/synthetic/: the seeded synthetic scene generator (library quarch_synthetic),
#    also able to write a COLMAP database of a scene through plugin/.
#  - tests/{sdp,calib,projective,plugin}/*_test.cc: one GoogleTest executable each,
#    registered with ctest.
#  - any */*_benchmark.cc under calib/, projective/, plugin/, tests/: one executable
#    each, named after the file, in build/bin/.
#  - tests/python/: pytest tests, run by scripts/test.sh.
include(GoogleTest)

# quarch_synthetic: the pure scene generator (no file formats).
# quarch_synthetic_db: tests/synthetic/*_database.cc and *_model.cc, which write a
# synthetic scene as a COLMAP database or sparse model (through plugin/).
file(GLOB QUARCH_SYNTHETIC_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/synthetic/*.cc)
set(QUARCH_SYNTHETIC_DB_SOURCES ${QUARCH_SYNTHETIC_SOURCES})
list(FILTER QUARCH_SYNTHETIC_SOURCES EXCLUDE REGEX ".*_(database|model)\\.cc$")
list(FILTER QUARCH_SYNTHETIC_DB_SOURCES INCLUDE REGEX ".*_(database|model)\\.cc$")
add_library(quarch_synthetic STATIC ${QUARCH_SYNTHETIC_SOURCES})
target_link_libraries(quarch_synthetic PUBLIC quarch_util)
if(QUARCH_SYNTHETIC_DB_SOURCES)
  add_library(quarch_synthetic_db STATIC ${QUARCH_SYNTHETIC_DB_SOURCES})
  target_link_libraries(quarch_synthetic_db PUBLIC quarch_synthetic quarch_plugin)
else()
  add_library(quarch_synthetic_db INTERFACE)
  target_link_libraries(quarch_synthetic_db INTERFACE quarch_synthetic quarch_plugin)
endif()

set(QUARCH_TEST_DEFINITIONS
  QUARCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  QUARCH_SHARED_DIR="${QUARCH_SHARED_DIR}"
  QUARCH_BINARY_DIR="${CMAKE_BINARY_DIR}")

# tests/<area>/*_test.cc links only what its area needs, so that work in one
# library does not hold up the tests of another.
function(quarch_add_tests area)
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cc)
  foreach(src ${sources})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main GTest::gmock)
    target_compile_definitions(${name} PRIVATE ${QUARCH_TEST_DEFINITIONS})
    gtest_discover_tests(${name}
      DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "QT_QPA_PLATFORM=offscreen" TIMEOUT 1500)
  endforeach()
endfunction()

quarch_add_tests(sdp quarch_sdp)
quarch_add_tests(calib quarch_calib quarch_synthetic)
quarch_add_tests(projective quarch_projective quarch_synthetic)
quarch_add_tests(plugin quarch_synthetic_db quarch_plugin)
# Tests of plugin/ run the quarch executable: build it first.
file(GLOB _plugin_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/plugin/*_test.cc)
foreach(src ${_plugin_tests})
  get_filename_component(name ${src} NAME_WE)
  add_dependencies(${name} quarch)
endforeach()

file(GLOB QUARCH_BENCHMARK_SOURCES CONFIGURE_DEPENDS
  ${CMAKE_SOURCE_DIR}/calib/*_benchmark.cc ${CMAKE_SOURCE_DIR}/calib/*/*_benchmark.cc
  ${CMAKE_SOURCE_DIR}/projective/*_benchmark.cc
  ${CMAKE_SOURCE_DIR}/plugin/*_benchmark.cc
  ${CMAKE_CURRENT_SOURCE_DIR}/*_benchmark.cc ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_benchmark.cc)
# tests/tools/*.cc: small executables for scripts (e.g. the demo's synthetic
# database), built into build/bin/ like the benchmarks.
file(GLOB QUARCH_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cc)
list(APPEND QUARCH_BENCHMARK_SOURCES ${QUARCH_TOOL_SOURCES})
foreach(src ${QUARCH_BENCHMARK_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE quarch_synthetic_db quarch_plugin)
  target_compile_definitions(${name} PRIVATE ${QUARCH_TEST_DEFINITIONS})
endforeach()

# ---- BEGIN sdp (issue 3): SDPA reference for the SDP cross-check test and
# benchmark only (quarch_sdp itself never links SDPA).
find_library(QUARCH_SDPA_LIB NAMES libsdpa.a sdpa PATHS /usr/lib /usr/lib/x86_64-linux-gnu)
if(QUARCH_SDPA_LIB)
  set(QUARCH_SDPA_LIBS ${QUARCH_SDPA_LIB} dmumps_seq mumps_common_seq pord_seq mpiseq_seq
      lapack blas gfortran pthread)
  foreach(_t sdp_crosscheck_test sdp_benchmark)
    if(TARGET ${_t})
      target_link_libraries(${_t} PRIVATE ${QUARCH_SDPA_LIBS})
    endif()
  endforeach()
else()
  message(WARNING "SDPA (libsdpa-dev) not found: sdp_crosscheck_test / sdp_benchmark will not link")
endif()
# ---- END sdp

# ---- BEGIN stage benchmark (issue 4): quarch_stage_benchmark runs the whole
# self-calibration on SDPA through tests/bench/sdpa_sdp_solver.h (which wraps
# tests/sdp/sdpa_reference.h); it links SDPA like the sdp block above.
if(QUARCH_SDPA_LIB AND TARGET quarch_stage_benchmark)
  target_link_libraries(quarch_stage_benchmark PRIVATE ${QUARCH_SDPA_LIBS})
endif()
# ---- END stage benchmark

# ---- BEGIN dsdp reference (issues 3, 4): DSDP 5.8 (libdsdp-dev), a second,
# single-threaded reference solver beside SDPA, for dsdp_reference_test,
# sdp_benchmark and quarch_stage_benchmark (tests/sdp/dsdp_reference.h,
# tests/bench/dsdp_sdp_solver.h). Those targets see QUARCH_HAVE_DSDP; without
# DSDP they still build, without their DSDP parts.
find_library(QUARCH_DSDP_LIB NAMES dsdp PATHS /usr/lib /usr/lib/x86_64-linux-gnu)
find_path(QUARCH_DSDP_INCLUDE_DIR dsdp/dsdp5.h)
if(QUARCH_DSDP_LIB AND QUARCH_DSDP_INCLUDE_DIR)
  foreach(_t dsdp_reference_test sdp_benchmark quarch_stage_benchmark)
    if(TARGET ${_t})
      target_link_libraries(${_t} PRIVATE ${QUARCH_DSDP_LIB} lapack blas)
      target_include_directories(${_t} PRIVATE ${QUARCH_DSDP_INCLUDE_DIR})
      target_compile_definitions(${_t} PRIVATE QUARCH_HAVE_DSDP=1)
    endif()
  endforeach()
else()
  message(WARNING "DSDP (libdsdp-dev) not found: dsdp_reference_test is skipped and "
                  "sdp_benchmark / quarch_stage_benchmark are built without --reference dsdp")
endif()
# ---- END dsdp reference
