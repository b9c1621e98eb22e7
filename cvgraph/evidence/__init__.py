"""Evidence shared by every estimator: FAISS retrieval, recall, position fixes."""
