# fingertrack-view's drawing (issue 6): the latest LCM messages of the daemon and one composed
# picture of them. No window here; the tool opens it.
ft_add_library(ft_viewer SOURCES view.cpp DEPS ft_camera ft_lcmtypes opencv_core opencv_imgproc)
