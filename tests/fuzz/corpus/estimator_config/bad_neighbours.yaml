preprocess: {voxel_size_m: 0.4}
lidar: {neighbours: 10, min_neighbours: 12}
