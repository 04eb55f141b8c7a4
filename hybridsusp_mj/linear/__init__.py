"""The rig's linear model: quarter-car plants with their actuators and W_k
(:mod:`~hybridsusp_mj.linear.plants`) and the LQ/covariance design on them
(:mod:`~hybridsusp_mj.linear.design`), one layer below the bounds and the LQ controllers."""
