"""The other architectures of the paper's comparison (GCN, RGCN, GG-NN, RGCN+GAT).

Each registers itself with `sngnn_ros.model.register_architecture`.
"""
