"""Small-network machinery shared by SAC, ReBA and the models: stacked MLPs, fused Adam, AGC."""
