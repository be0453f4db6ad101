# twosq_render_images: the example image pair, rendered from the shipped meshes (scripts/make-example-images).
add_executable(twosq_render_images render_images.cpp)
target_link_libraries(twosq_render_images PRIVATE twosquared::render twosquared::image twosquared::meshio)
