//! URDF and robot-config files that are not plain UTF-8: a URDF saved as UTF-16 (with its
//! byte-order mark) or declared ISO-8859-1 loads as the UTF-8 file does; a byte that is not
//! UTF-8 is located, and an encoding kle3 does not read is refused by name. Each was refused
//! before as "cannot read: stream did not contain valid UTF-8", without a place.

use std::path::{Path, PathBuf};

use kle3_robots::{load_urdf, read_urdf_text, urdf_dir, RigidBodyPlant, RobotConfig};

/// A file in a fresh temporary folder (removed with the returned guard).
struct Temp(PathBuf);

impl Temp {
    fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("kle3-enc-{tag}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

impl Drop for Temp {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn cart_text() -> String {
    std::fs::read_to_string(urdf_dir().join("cart_double_pendulum.urdf")).unwrap()
}

/// `text` in UTF-16 after its byte-order mark (U+FEFF in the file's byte order).
fn utf16(text: &str, little: bool) -> Vec<u8> {
    let units = "\u{feff}".encode_utf16().chain(text.encode_utf16());
    units
        .flat_map(|u| [u.to_le_bytes(), u.to_be_bytes()][usize::from(!little)])
        .collect()
}

fn err(path: &Path) -> String {
    load_urdf(path).expect_err("must be refused").to_string()
}

#[test]
fn a_urdf_saved_as_utf16_loads_as_the_utf8_file_does() {
    let t = Temp::new("u16");
    let text = cart_text();
    let want = load_urdf(&urdf_dir().join("cart_double_pendulum.urdf")).unwrap();
    // With and without an encoding in the declaration; little and big endian.
    let declared = text.replace(
        "<?xml version=\"1.0\"?>",
        "<?xml version=\"1.0\" encoding=\"UTF-16\"?>",
    );
    assert_ne!(
        declared, text,
        "the cart's URDF starts with an XML declaration"
    );
    for (i, (body, little)) in [(&text, true), (&text, false), (&declared, true)]
        .into_iter()
        .enumerate()
    {
        let p = t.write(&format!("cart{i}.urdf"), &utf16(body, little));
        assert_eq!(read_urdf_text(&p).unwrap(), *body);
        let got = load_urdf(&p).unwrap();
        assert_eq!(got, want, "case {i}");
    }
}

const LATIN1_ROBOT: &[u8] = b"<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>\n<!-- caf\xe9 -->\n<robot name=\"r\xe9\">\n<link name=\"world\"/>\n<joint name=\"j\" type=\"revolute\"><parent link=\"world\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/></joint>\n<link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"0.1\" ixy=\"0\" ixz=\"0\" iyy=\"0.1\" iyz=\"0\" izz=\"0.1\"/></inertial></link>\n</robot>\n";

#[test]
fn a_urdf_declared_latin1_is_read_as_latin1() {
    let t = Temp::new("latin1");
    let p = t.write("r.urdf", LATIN1_ROBOT);
    let m = load_urdf(&p).unwrap();
    assert_eq!(m.name, "ré");
    assert_eq!(m.nq(), 1);
    // The declaration's name in any case and either quote.
    let q = t.write(
        "q.urdf",
        &[
            b"<?xml version='1.0' encoding='latin1'?>".as_slice(),
            &LATIN1_ROBOT[LATIN1_ROBOT.iter().position(|&b| b == b'\n').unwrap()..],
        ]
        .concat(),
    );
    assert_eq!(load_urdf(&q).unwrap().name, "ré");
}

#[test]
fn a_byte_that_is_not_utf8_in_an_undeclared_urdf_is_located_with_the_way_out() {
    let t = Temp::new("undeclared");
    let start = LATIN1_ROBOT.iter().position(|&b| b == b'\n').unwrap() + 1;
    let p = t.write("r.urdf", &LATIN1_ROBOT[start..]);
    assert_eq!(
        err(&p),
        format!(
            "{}:1:9: byte 0xe9 is not UTF-8; expected a UTF-8 text file; a Latin-1 file \
             declares it: <?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>",
            p.display()
        )
    );
    // The same file through the plant's loader (with a config) and the rigid-body loader.
    let cfg = t.write("r.toml", b"");
    let Err(e) = RigidBodyPlant::from_files_with_warnings(&p, Some(&cfg)) else {
        panic!("accepted");
    };
    let e = e.to_string();
    assert!(e.contains(":1:9: byte 0xe9 is not UTF-8"), "{e}");
    let e = kle3_robots::load_rigid_body(&p).unwrap_err().to_string();
    assert!(e.contains(":1:9: byte 0xe9 is not UTF-8"), "{e}");
}

#[test]
fn an_encoding_kle3_does_not_read_is_refused_by_its_name() {
    let t = Temp::new("sjis");
    let text = String::from_utf8_lossy(LATIN1_ROBOT).replace("ISO-8859-1", "Shift_JIS");
    let p = t.write("r.urdf", text.as_bytes());
    assert_eq!(
        err(&p),
        format!(
            "{}:1: <?xml encoding=\"Shift_JIS\">: not supported; expected UTF-8, UTF-16 or \
             ISO-8859-1",
            p.display()
        )
    );
}

#[test]
fn a_byte_that_is_not_utf8_in_a_robot_config_is_located() {
    let t = Temp::new("config");
    let p = t.write(
        "robot.toml",
        b"# robot config\n[joints.cart_slider]\ndamping = 0.1 # \xb5\n",
    );
    let e = RobotConfig::load(&p).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: line 3, column 17: byte 0xb5 is not UTF-8; expected a UTF-8 text file",
            p.display()
        )
    );
    // The quadrotor's thruster config goes through the same reader.
    let body = urdf_dir().join("quadrotor.urdf");
    let Err(e) = kle3_robots::Quadrotor::from_files(&body, &p) else {
        panic!("accepted");
    };
    let e = e.to_string();
    assert!(
        e.contains("line 3, column 17: byte 0xb5 is not UTF-8"),
        "{e}"
    );
    // A config that is not there says so, as before.
    let e = RobotConfig::load(&t.0.join("missing.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.toml: cannot read: No such file"), "{e}");
}
