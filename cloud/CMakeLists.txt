# cloud: PCL point types, meshes and their rasterizer, point cloud and mesh I/O, depth images
# and the regridding of unorganized scenes. Uses core, PCL, OpenCV (imgcodecs).
binpick_layer(cloud SOURCES mesh.cpp cloud_io.cpp ply_read.cpp regrid.cpp depth_image.cpp
  PUBLIC binpick_core ${PCL_LIBRARIES} PRIVATE opencv_core opencv_imgcodecs)
target_include_directories(binpick_cloud SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_compile_definitions(binpick_cloud PUBLIC ${PCL_DEFINITIONS})
if(BINPICK_PCH)
  target_precompile_headers(binpick_cloud PRIVATE ${BINPICK_PCH_HEADERS})
endif()
