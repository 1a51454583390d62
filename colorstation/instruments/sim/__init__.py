"""instruments/sim"""
