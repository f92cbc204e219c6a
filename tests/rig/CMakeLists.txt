# The virtual rig's fill callback against a bare ArvFakeCamera, and the served rig against the
# daemon's Aravis source over GigE Vision on loopback. Every test runs under
# tests/publish/netns_run.sh (root): the served cameras need a private network namespace with
# 127.0.0.2 on its lo; the target's emulator is the wrapper, which gtest_discover_tests uses.
set(CMAKE_CROSSCOMPILING_EMULATOR /bin/sh ${FT_NETNS_RUN})
ft_add_test(rig_test SOURCES virtual_rig_test.cpp DEPS ft_rig ft_aravis PkgConfig::ARAVIS)
