"""Models: the LSTM autoencoder and the baselines' networks (``nn.Module`` only, built from
configs), the encoder that turns windows into classifier input, the SVM, the MCBE, training
loops and checkpoints. Import from the submodules.
"""
