# sim: scene synthesis, the synthetic camera over a bin of parts. Uses cloud.
binpick_layer(sim SOURCES synth.cpp structured_light.cpp PUBLIC binpick_cloud)
binpick_use_pch(binpick_sim)
