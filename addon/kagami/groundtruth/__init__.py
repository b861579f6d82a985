# Ground-truth footage generator: BVH -> rendered shot, keyframes and true motion.
