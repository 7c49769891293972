"""The paper's results reproduced: Table 2, the open conventions, the round-off sensitivity."""
