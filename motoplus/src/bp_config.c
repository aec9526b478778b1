/** bp_config.c - default configuration of the controller application. */
#include "bp_config.h"

BP_CONFIG g_bpConfig = {
    11000, 0UL,
    {0.0, -1000.0, -800.0}, {1500.0, 1000.0, 500.0},
    1e-3, 100.0, 500.0, 1000, 8, 1
};

void bpConfigDefaults(BP_CONFIG *cfg)
{
    cfg->port = 11000;
    cfg->bindAddr = 0UL;
    cfg->boxMin[0] = 0.0;
    cfg->boxMin[1] = -1000.0;
    cfg->boxMin[2] = -800.0;
    cfg->boxMax[0] = 1500.0;
    cfg->boxMax[1] = 1000.0;
    cfg->boxMax[2] = 500.0;
    cfg->orthoTol = 1e-3;
    cfg->defaultApproach = 100.0;
    cfg->maxApproach = 500.0;
    cfg->heartbeatMs = 1000;
    cfg->pollMs = 8;
    cfg->verbose = 1;
}
