# fingertrack-view (docs/viewer.md): the live view as an LCM client of fingertrackd, in an
# OpenCV highgui window (Qt on Debian 12). Only this tool needs highgui: the library draws.
find_package(OpenCV 4 REQUIRED COMPONENTS highgui)
add_executable(fingertrack-view main.cpp)
target_link_libraries(fingertrack-view PRIVATE ft_viewer ft_publish opencv_highgui opencv_imgcodecs CLI11::CLI11
                      ft_warnings)
install(TARGETS fingertrack-view RUNTIME DESTINATION bin)
