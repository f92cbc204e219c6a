ft_add_test(aravis_decoding_test SOURCES frame_decoding_test.cpp DEPS ft_aravis)
# Runs against two arv-fake-gv-camera-0.8 processes in a private network namespace of its own
# (the binary re-executes itself under `unshare -n`), so it needs root and aravis-tools.
ft_add_test(aravis_camera_test SOURCES aravis_source_test.cpp DEPS ft_aravis PkgConfig::ARAVIS)
