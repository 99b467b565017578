# Embedding examples are added here as the library API lands.
