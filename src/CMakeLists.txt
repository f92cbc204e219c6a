# Layers, lowest first. Each may link only the layers above it in this list.
add_subdirectory(core)
add_subdirectory(camera)
add_subdirectory(model)
add_subdirectory(vision)
add_subdirectory(stereo)
add_subdirectory(matching)
add_subdirectory(pipeline)
add_subdirectory(sim)
