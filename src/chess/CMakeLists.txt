# The chess demo's board logic (issue 6): a virtual board on the table, what a grab and a
# release of the fingertip do to it, and a top-view image. An LCM client's library: it needs
# only the published messages, not the tracker.
ft_add_library(ft_chess SOURCES board.cpp game.cpp render.cpp
               DEPS ft_core opencv_core opencv_imgproc)
