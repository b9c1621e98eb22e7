"""CVM-Net-I in torch: NetVLAD, the two-branch model, loss, training, embedding."""
