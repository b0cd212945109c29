# One library target per concept; see docs/architecture.md. Nothing here links gRPC.
add_subdirectory(base)
add_subdirectory(geometry)
add_subdirectory(capture)
add_subdirectory(bsdf)
add_subdirectory(render)
add_subdirectory(eval)
add_subdirectory(synth)
add_subdirectory(fit)
