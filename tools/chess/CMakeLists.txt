# fingertrack-chess (docs/chess.md): the chess demo as an LCM client of fingertrackd. It needs
# the message types and channel names only (ft_publish for the names), not the tracker.
add_executable(fingertrack-chess main.cpp)
target_link_libraries(fingertrack-chess PRIVATE ft_chess ft_publish opencv_imgcodecs CLI11::CLI11 ft_warnings)
install(TARGETS fingertrack-chess RUNTIME DESTINATION bin)
