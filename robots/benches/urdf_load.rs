//! Loading a URDF chain of 5000 links (linear-time parse and tree build).

use criterion::{criterion_group, criterion_main, Criterion};

fn chain(n: usize) -> String {
    let inertial = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;
    let mut s = String::from("<robot name=\"chain\">\n");
    s.push_str(&format!("<link name=\"l0\">{inertial}</link>\n"));
    for k in 1..n {
        s.push_str(&format!("<link name=\"l{k}\">{inertial}</link>\n"));
        s.push_str(&format!(
            "<joint name=\"j{k}\" type=\"revolute\"><parent link=\"l{}\"/><child link=\"l{k}\"/><origin xyz=\"0 0 0.1\"/><axis xyz=\"0 1 0\"/><limit lower=\"-1\" upper=\"1\" effort=\"5\" velocity=\"1\"/></joint>\n",
            k - 1
        ));
    }
    s.push_str("</robot>\n");
    s
}

fn bench(c: &mut Criterion) {
    for n in [1000, 5000] {
        let text = chain(n);
        c.bench_function(&format!("parse_urdf chain of {n} links"), |b| {
            b.iter(|| kle3_robots::parse_urdf(&text, "chain.urdf").unwrap())
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
