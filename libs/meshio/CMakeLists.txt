# twosquared::meshio — mesh files via OpenMesh (OBJ/PLY/OFF/STL) and tinygltf (glTF/GLB), one reader/writer per
# format behind one registry. stb: stb_image_write for OBJ textures (libstb.so, which libtinygltf also uses).
find_package(TinyGLTF REQUIRED)  # Debian ships the implementation (with stb_image) as libtinygltf.so
twosq_library(meshio EXPORTED SOURCES src/mesh_io.cpp src/mesh_io_openmesh.cpp src/mesh_io_gltf.cpp src/mesh_io_obj.cpp
              PRIVATE twosq_image OpenMeshCore TinyGLTF::TinyGLTF stb)
