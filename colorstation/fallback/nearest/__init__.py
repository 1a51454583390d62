"""fallback/nearest"""
