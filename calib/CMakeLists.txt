# quarch_sdp: the bundled interior-point SDP solver (calib/sdp/), Eigen only.
# quarch_calib: self-calibration (QUARCH, DAQ branch-and-prune) on top of it.
# Neither knows COLMAP's formats: they must not depend on plugin/.
function(quarch_glob_sources out dir)
  file(GLOB_RECURSE sources CONFIGURE_DEPENDS ${dir}/*.cc)
  list(FILTER sources EXCLUDE REGEX ".*_(test|benchmark)\\.cc$")
  set(${out} ${sources} PARENT_SCOPE)
endfunction()

quarch_glob_sources(QUARCH_SDP_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/sdp)
if(QUARCH_SDP_SOURCES)
  add_library(quarch_sdp STATIC ${QUARCH_SDP_SOURCES})
  target_link_libraries(quarch_sdp PUBLIC quarch_util)
else()
  add_library(quarch_sdp INTERFACE)
  target_link_libraries(quarch_sdp INTERFACE quarch_util)
endif()

quarch_glob_sources(QUARCH_CALIB_SOURCES ${CMAKE_CURRENT_SOURCE_DIR})
list(FILTER QUARCH_CALIB_SOURCES EXCLUDE REGEX ".*/calib/sdp/.*")
if(QUARCH_CALIB_SOURCES)
  add_library(quarch_calib STATIC ${QUARCH_CALIB_SOURCES})
  # OpenCV: solvePnPRansac for the re-registration of views (metric_registration.h).
  target_link_libraries(quarch_calib PUBLIC quarch_util quarch_sdp Ceres::ceres CGAL::CGAL
                        ${OpenCV_LIBS})
  target_include_directories(quarch_calib PUBLIC ${OpenCV_INCLUDE_DIRS})
else()
  add_library(quarch_calib INTERFACE)
  target_link_libraries(quarch_calib INTERFACE quarch_util quarch_sdp Ceres::ceres CGAL::CGAL)
endif()
