# Header-only: the BSDF is a template over its scalar (float, double, Dual<N>).
add_library(groomlight_bsdf INTERFACE)
add_library(groomlight::bsdf ALIAS groomlight_bsdf)
target_link_libraries(groomlight_bsdf INTERFACE groomlight::base)

if(GROOMLIGHT_BUILD_TESTS)
  groomlight_add_gtest(groomlight_bsdf_tests SOURCES chiang_hair_test.cpp
    LIBS groomlight::bsdf LABELS unit)
endif()
