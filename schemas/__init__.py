"""The lake's table schemas (Arrow), their versions and the generated data dictionary."""
