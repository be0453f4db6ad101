# twosquared::image3d — from a sampled field to a clean keyframe mesh (the iso-surface: VTK's FlyingEdges3D;
# coincident vertices merged and floaters removed: VTK's cleaning and connectivity filters; decimation: OpenMesh's
# quadric decimater; colours projected from the front image) and the Hunyuan3D-2-shaped pipeline's numerics (flow
# sampling with guidance, coarse-to-fine occupancy decoding). Linked by the image_to_3d plugin and its bench.
find_package(VTK 9.1 REQUIRED COMPONENTS CommonCore CommonDataModel FiltersCore)
find_package(OpenMesh REQUIRED)
twosq_library(image3d SOURCES src/meshing.cpp src/hunyuan.cpp PUBLIC twosquared::image
              PRIVATE VTK::CommonCore VTK::CommonDataModel VTK::FiltersCore OpenMeshCore OpenMeshTools)
