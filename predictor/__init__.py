"""Task outcome prediction: segmentation, HMM alignment, per-state classifiers, online detector."""
