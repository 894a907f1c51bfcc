"""What a person looks at: stick figures, error tables and the reconstruction's figures; files
written atomically."""
