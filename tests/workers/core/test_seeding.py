from workers.core.seeding import Stream, derive_seed, numpy_generator, torch_generator


def test_streams_of_one_seed_differ_and_are_reproducible() -> None:
    seeds = {derive_seed(7, stream) for stream in Stream}
    assert len(seeds) == len(Stream)
    assert derive_seed(7, Stream.EVALUATION, 3, 1) == derive_seed(7, Stream.EVALUATION, 3, 1)
    assert derive_seed(7, Stream.EVALUATION, 3, 1) != derive_seed(7, Stream.EVALUATION, 1, 3)
    assert 0 <= derive_seed(2**40, Stream.ACTION_NOISE) < 2**63


def test_generators_follow_their_stream() -> None:
    a = torch_generator(1, Stream.UPDATE_NOISE).initial_seed()
    b = torch_generator(1, Stream.NETWORK_INIT).initial_seed()
    assert a != b and a == derive_seed(1, Stream.UPDATE_NOISE)
    x = numpy_generator(1, Stream.ACTION_NOISE).standard_normal(3)
    y = numpy_generator(1, Stream.ACTION_NOISE).standard_normal(3)
    assert (x == y).all()
