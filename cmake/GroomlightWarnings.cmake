# Warnings for our own code only (generated and third-party code is exempt).
add_library(groomlight_warnings INTERFACE)
target_compile_options(groomlight_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
  -Wno-missing-field-initializers)
if(GROOMLIGHT_WARNINGS_AS_ERRORS)
  target_compile_options(groomlight_warnings INTERFACE -Werror)
endif()
# Replay determinism: the same arithmetic whether a value is traced or re-weighted later.
target_compile_options(groomlight_warnings INTERFACE -ffp-contract=off)
