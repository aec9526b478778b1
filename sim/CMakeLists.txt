# sim: scene synthesis, the synthetic camera over a bin of parts, the bin's truth. Uses stages.
binpick_layer(sim SOURCES synth.cpp structured_light.cpp PUBLIC binpick_stages)
binpick_use_pch(binpick_sim)
