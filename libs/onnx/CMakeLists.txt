# twosquared::onnx — model cards and checked ONNX Runtime sessions for plugins that run pretrained networks.
# ONNX Runtime is the prebuilt library scripts/install-deps unpacks; its .so is symbol-versioned, so the one linked
# is the one installed beside the SDK.
set(TWOSQ_ONNXRUNTIME_DIR "${PROJECT_SOURCE_DIR}/third_party/onnxruntime" CACHE PATH
    "ONNX Runtime: lib/libonnxruntime.so.1 and include/onnxruntime_cxx_api.h")
if(NOT EXISTS "${TWOSQ_ONNXRUNTIME_DIR}/lib/libonnxruntime.so.1" OR
   NOT EXISTS "${TWOSQ_ONNXRUNTIME_DIR}/include/onnxruntime_cxx_api.h")
  message(FATAL_ERROR "ONNX Runtime not found in TWOSQ_ONNXRUNTIME_DIR=${TWOSQ_ONNXRUNTIME_DIR} "
                      "(run scripts/install-deps, which unpacks it there, or configure with -DTWOSQ_WITH_ONNX=OFF "
                      "to build without twosquared::onnx, diff3f_onnx and image_to_3d)")
endif()
add_library(twosq_onnxruntime SHARED IMPORTED)
set_target_properties(twosq_onnxruntime PROPERTIES
  IMPORTED_LOCATION "${TWOSQ_ONNXRUNTIME_DIR}/lib/libonnxruntime.so.1" IMPORTED_SONAME "libonnxruntime.so.1"
  INTERFACE_INCLUDE_DIRECTORIES "${TWOSQ_ONNXRUNTIME_DIR}/include")
twosq_library(onnx EXPORTED SOURCES src/onnx.cpp PUBLIC twosquared::image PRIVATE twosq_onnxruntime)
install(FILES "${TWOSQ_ONNXRUNTIME_DIR}/lib/libonnxruntime.so.1" DESTINATION ${CMAKE_INSTALL_LIBDIR})
