"""Design studies: conditions of one evaluation compared, their statistics and report."""
